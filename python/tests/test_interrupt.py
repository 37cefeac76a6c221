"""Long calls release the GIL and stop on Ctrl-C (KeyboardInterrupt)."""

import os
import subprocess
import sys
import textwrap
import threading
import time

import cannula

CHILD = textwrap.dedent("""
    import os, signal, sys, threading, time
    import cannula
    scene = cannula.load_scene(sys.argv[1]).load()
    call = sys.argv[2]
    threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT)).start()
    started = time.monotonic()
    try:
        if call == "plan":
            # an unreachable target: restarts go on to the cap, far beyond 1 s
            cannula.plan(scene, [10.0, 10.0, 80.0], max_restarts=1000000)
        else:
            cannula.batch(scene, targets=[scene.target] * 100000, threads=2,
                          restarts=50, patience=0)
    except KeyboardInterrupt:
        print("interrupted after %.2f s" % (time.monotonic() - started))
        sys.exit(0)
    print("not interrupted")
    sys.exit(1)
""")


def run_child(example_path, call):
    started = time.monotonic()
    run = subprocess.run([sys.executable, "-c", CHILD, str(example_path), call],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ))
    return run, time.monotonic() - started


def test_ctrl_c_stops_plan(example_path):
    run, _ = run_child(example_path, "plan")
    assert run.returncode == 0, run.stdout + run.stderr
    seconds = float(run.stdout.split()[2])
    assert 0.9 < seconds < 5.0


def test_ctrl_c_stops_batch(example_path):
    run, _ = run_child(example_path, "batch")
    assert run.returncode == 0, run.stdout + run.stderr
    seconds = float(run.stdout.split()[2])
    assert 0.9 < seconds < 5.0


def test_plan_releases_the_gil(example_path):
    scene = cannula.load_scene(example_path).load()
    ticks = 0
    done = threading.Event()

    def count():
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    try:
        started = time.monotonic()
        plans = 0
        while time.monotonic() - started < 1.0:
            cannula.plan(scene, restarts=40, max_restarts=40, patience=0)
            plans += 1
    finally:
        done.set()
        counter.join()
    # The counter ticked while C++ planned. Were the GIL held during a plan,
    # the counter would get about one tick between two plans.
    assert ticks > 5 * plans + 20, (ticks, plans)
