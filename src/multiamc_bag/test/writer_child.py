"""A recorder in its own process, for the crash tests: ``writer_child.py BAG STEPS SLEEP_S {none|signals}``.

Writes y = k, u = -k, theta_sigma = k/2, y_ref = 1, beta = [k, k+1], diagnostics = [k, 1, 0, 0.5]
and /clock at every step, with the chunk flush interval at 50 ms; prints 'ready' after the first
step. With 'signals' it installs install_close_on_signal and turns KeyboardInterrupt into exit 130.
"""
import signal
import sys
import time

from multiamc_bag import BagRecorder, install_close_on_signal


def main(path, steps, pause, mode):
    rec = BagRecorder(path, "/multiamc", 0.1, {"scheme": "amc", "theta": 0.5, "case": "ideal", "seed": 1,
                                               "steps": steps, "mode": "lock-step"}, flush_interval_s=0.05)
    if mode == "signals":
        signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C even if started in the background
        install_close_on_signal(rec)
    rec.write("y_history", 0, [0.0, 0.0, 0.0, 0.0])
    for k in range(steps):
        rec.write("/clock", k, k * 100_000_000)
        rec.write("y", k, float(k))
        rec.write("theta_sigma", k, k / 2)
        rec.write("beta", k, [k, k + 1.0])
        rec.write("diagnostics", k, [k, 1, 0.0, 0.5])
        rec.write("u", k, -float(k))
        rec.write("y_ref", k, 1.0)
        if k == 0:
            print("ready", flush=True)
        time.sleep(pause)
    rec.close()


if __name__ == "__main__":
    try:
        main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4])
    except KeyboardInterrupt:
        sys.exit(130)
