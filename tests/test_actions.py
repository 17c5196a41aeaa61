"""The single action validation gate and the per-cycle action buffer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoal.world.actions import ActionFields, Actions, validate_action


def test_clean_action_passes_unchanged():
    fields, problems = validate_action(
        {
            "v": 1,
            "id": 2,
            "tick": 7,
            "thrust": [0.5, -1, 0],
            "fins": [0.25, -0.5],
            "emit": True,
            "dock": 3,
        },
        5,
    )
    assert problems == []
    assert fields == ActionFields(thrust=(0.5, -1.0, 0.0), fins=(0.25, -0.5), emit=True, dock=3)


def test_absent_fields_mean_no_thrust_no_fins_no_dock_and_emitter_unchanged():
    fields, problems = validate_action({}, 3)
    assert problems == []
    assert fields == ActionFields()
    assert fields.emit is None and fields.dock == -1


@pytest.mark.parametrize(
    "bad,reason",
    [
        ({"thrust": [math.nan, 0, 0]}, "act.thrust[0]: expected a finite number, got nan"),
        ({"thrust": [0, math.inf, 0]}, "act.thrust[1]: expected a finite number, got inf"),
        ({"fins": [0, -math.inf]}, "act.fins[1]: expected a finite number"),
        ({"thrust": "full ahead"}, "act.thrust: expected a list of 3 numbers, got str"),
        ({"thrust": [0, "1", 0]}, "act.thrust[1]: expected a number, got str"),
        ({"thrust": [True, 0, 0]}, "act.thrust[0]: expected a number, got bool"),
        ({"thrust": [0.0] * 1_000_000}, "act.thrust: expected 3 numbers, got 1000000 items"),
        ({"fins": [0.1]}, "act.fins: expected 2 numbers, got 1 items"),
        ({"emit": 1}, "act.emit: expected true or false, got int"),
        ({"dock": 2.0}, "act.dock: expected an agent id"),
        ({"dock": True}, "act.dock: expected an agent id"),
        ({"dock": 9}, "act.dock: no agent 9"),
        ({"dock": -2}, "act.dock: no agent -2"),
        ({1: 0.5}, "act: keys must be strings"),
    ],
)
def test_non_finite_and_wrongly_typed_values_reject_the_action_with_a_reason(bad, reason):
    fields, problems = validate_action(bad, 4)
    assert fields is None
    assert len(problems) == 1 and problems[0].startswith(reason), problems


def test_not_a_map_is_rejected():
    assert validate_action([0, 0, 0], 4) == (None, ["act: expected a map, got list"])
    assert validate_action(None, 4)[0] is None


def test_finite_out_of_range_values_are_clipped_with_a_note():
    fields, problems = validate_action({"thrust": [2.5, -7, 0.5], "fins": [1e300, -1.0001]}, 2)
    assert fields.thrust == (1.0, -1.0, 0.5)
    assert fields.fins == (1.0, -1.0)
    assert len(problems) == 4
    assert problems[0] == "act.thrust[0]: 2.5 is outside [-1, 1], clipped to 1.0"


def test_unknown_keys_are_noted_and_ignored():
    fields, problems = validate_action({"thrust": [0.1, 0, 0], "warp": 9}, 2)
    assert fields.thrust == (0.1, 0.0, 0.0)
    assert problems == ["act.warp: unknown action key, ignored"]


def test_numpy_values_are_accepted():
    fields, problems = validate_action(
        {
            "thrust": np.array([0.1, 0.2, 0.3]),
            "fins": [np.float64(0.5), np.int64(0)],
            "dock": np.int64(1),
            "emit": np.bool_(False),
        },
        2,
    )
    assert problems == []
    assert fields == ActionFields((0.1, 0.2, 0.3), (0.5, 0.0), False, 1)


def test_from_fields_latest_per_agent_as_arrays():
    fields = {0: validate_action({"thrust": [0.2, 0, 0], "emit": True}, 3)[0],
              2: validate_action({"fins": [0.5, 0]}, 3)[0]}
    actions = Actions.from_fields(3, fields)
    np.testing.assert_array_equal(actions.present, [True, False, True])
    np.testing.assert_array_equal(actions.thrust[0], [0.2, 0, 0])
    np.testing.assert_array_equal(actions.emit_set, [True, False, False])
    np.testing.assert_array_equal(actions.emit, [True, False, False])
    np.testing.assert_array_equal(actions.fins[2], [0.5, 0])
    np.testing.assert_array_equal(actions.dock, [-1, -1, -1])


def test_actions_none_is_no_effect():
    a = Actions.none(4)
    assert a.thrust.shape == (4, 3) and a.fins.shape == (4, 2)
    assert not a.present.any() and not a.emit_set.any() and np.all(a.dock == -1)
