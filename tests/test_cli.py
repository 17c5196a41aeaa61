"""The ``shoal`` entry point: every command is listed, and a command loads only its own module."""

from __future__ import annotations

import subprocess
import sys

from shoal.cli import COMMANDS, main


def test_help_lists_every_command(capsys) -> None:
    try:
        main(["--help"])
    except SystemExit as stop:
        assert stop.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


def test_a_command_imports_only_its_own_module() -> None:
    code = (
        "import sys\n"
        "from shoal.cli import main\n"
        "try:\n    main(['kill', '--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in sys.modules if m in ('shoal.router.process', "
        "'shoal.analyzer.process', 'shoal.world.runtime.cli', 'shoal.world.runtime.process', "
        "'shoal.kill')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "['shoal.kill']"


def test_no_command_prints_help_and_fails(capsys) -> None:
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_run_help_imports_neither_zenoh_nor_numpy() -> None:
    code = (
        "import sys\n"
        "from shoal.cli import main\n"
        "try:\n    main(['run', '--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'zenoh', 'numpy'}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_the_help_names_the_scenario_load_picks() -> None:
    from shoal.argtypes import DEFAULT_SCENARIO
    from shoal.scenarios import DEFAULT

    assert DEFAULT_SCENARIO == DEFAULT


def test_ctl_says_in_one_line_when_closing_its_session_fails(capsys):
    import zenoh

    from shoal.world.runtime.ctlclient import close_quietly

    class Stuck:  # a session whose close times out, as on a loaded machine
        def close(self):
            raise zenoh.ZError("close timed out")

    close_quietly(Stuck())
    err = capsys.readouterr().err
    assert err.startswith("shoal ctl: closing the Zenoh session did not finish cleanly (close")
    assert err.count("\n") == 1 and "Traceback" not in err
