"""The GIL is released while a frame renders, and Ctrl-C stops a long
frame within a block of slices."""

import subprocess
import sys
import threading
import time

import numpy as np

import translucentvr as tvr


def dense_volume(n=48):
    z, y, x = np.mgrid[0:n, 0:n, 0:n].astype(np.float32) / n
    return tvr.Volume(((np.sin(9 * x) * np.cos(7 * y) + z) * 100).astype(np.float32))


TF = tvr.TransferFunction([(0, 1)], [(0, 0.8)], [(0, 0.6)], [(0, 0.02), (1, 0.05)])


def test_main_thread_runs_during_a_render():
    r = tvr.Renderer(dense_volume(), TF, width=256, height=256, shadow_res=256, backend="cpu")
    t0 = time.perf_counter()
    r.render(slices=100)
    short = time.perf_counter() - t0
    slices = max(200, int(100 * 1.0 / max(short, 1e-3)))  # about a second or more
    done = []
    th = threading.Thread(target=lambda: done.append(r.render(slices=slices)))
    count = 0
    t0 = time.perf_counter()
    th.start()
    while th.is_alive():
        count += 1
    took = time.perf_counter() - t0
    th.join()
    assert done and done[0].shape == (256, 256, 4)
    # Held by the render, the GIL would let this loop run a few switch
    # intervals (5 ms each) at most.
    assert took > 0.3, took
    assert count > 100_000, (count, took)


SCRIPT = r"""
import os, signal, sys, threading, time
# Python's own Ctrl-C handler, whatever this process inherited: a shell
# without job control starts background jobs with SIGINT ignored, and an
# ignored SIGINT never reaches Python (as under a CI runner started so).
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
import translucentvr as tvr
n = 48
z, y, x = np.mgrid[0:n, 0:n, 0:n].astype(np.float32) / n
vol = tvr.Volume(((np.sin(9 * x) * np.cos(7 * y) + z) * 100).astype(np.float32))
tf = tvr.TransferFunction([(0, 1)], [(0, 0.8)], [(0, 0.6)], [(0, 0.002), (1, 0.005)])
r = tvr.Renderer(vol, tf, width=384, height=384, shadow_res=256, backend="cpu")
t = time.perf_counter(); r.render(slices=200); per_slice = (time.perf_counter() - t) / 200
sent = []
def interrupt():
    sent.append(time.perf_counter())
    os.kill(os.getpid(), signal.SIGINT)
threading.Timer(0.5, interrupt).start()
t0 = time.perf_counter()
try:
    r.render(slices=20000)
    print("no interrupt", time.perf_counter() - t0)
    sys.exit(1)
except KeyboardInterrupt:
    late = time.perf_counter() - sent[0]
print(f"whole {per_slice * 20000:.2f} s late {late:.3f} s")
img = r.render(slices=50)
print("after", img.shape, bool(np.asarray(img).any()))
"""


def test_keyboard_interrupt_stops_a_long_render():
    p = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    print(p.stdout, p.stderr)
    assert p.returncode == 0, p.stdout + p.stderr
    words = p.stdout.split()
    whole, late = float(words[1]), float(words[4])
    assert whole > 5, f"the frame must be long to show anything: {whole} s"
    assert late < 1.0, f"KeyboardInterrupt {late} s after the signal"
    assert "after (384, 384, 4) True" in p.stdout
