import os
import signal
import threading

from shoal.signals import on_stop_signals


def test_the_first_stop_signal_calls_stop_once_from_a_thread_of_its_own():
    calls = []
    done = threading.Event()

    def stop():
        calls.append(threading.current_thread() is threading.main_thread())
        done.set()

    previous = on_stop_signals(stop)
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        assert done.wait(5.0)
        os.kill(os.getpid(), signal.SIGINT)  # the stop is under way: ignored
        done.clear()
        assert not done.wait(0.3)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    assert calls == [False]  # once, and never on the interrupted (main) thread


def test_a_signal_during_event_wait_never_deadlocks_the_waiting_thread():
    stop_event = threading.Event()
    previous = on_stop_signals(stop_event.set)
    try:
        timer = threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGTERM))
        timer.start()
        for _ in range(400):  # many short waits: a handler landing on a wake-up holds the lock
            if stop_event.wait(0.001):
                break
        assert stop_event.wait(5.0)
        timer.join()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
