"""A simulated bus served on TCP (127.0.0.1) in its own process, whose recorder of every goal
it received can be asked for on stdin: the truth a recording cut by kill -9 is checked against.

Run: ``python sim_truth.py CONFIG``. First stdout line: ``socket://127.0.0.1:PORT``. Then each
stdin line ``count`` answers with the number of goal writes recorded, ``dump`` with one JSON
list of ``[t, servo_id, position, instruction]`` (t: ``time.monotonic()``, the clock
gimbalctl's loop uses too). Serves until SIGTERM/SIGINT or the end of stdin.
"""

import json
import os
import signal
import sys
import threading

import simulator
from simulator.server import Server, tcp_listener


def answer(bus: simulator.SimulatedBus) -> None:
    for line in sys.stdin:
        word = line.strip()
        if word == "count":
            print(len(bus.recorder.goals), flush=True)
        elif word == "dump":
            goals = list(bus.recorder.goals)  # the client is dead: nothing appends any more
            print(json.dumps([[g.t, g.servo_id, g.position, g.instruction] for g in goals]),
                  flush=True)
    os.kill(os.getpid(), signal.SIGTERM)  # stdin closed: the test is done


def main() -> None:
    bus = simulator.SimulatedBus.from_toml(sys.argv[1], clock=simulator.WallClock())
    server = Server(bus)
    server.install_signal_handlers()
    with tcp_listener(0) as listener:
        print(f"socket://127.0.0.1:{listener.getsockname()[1]}", flush=True)
        threading.Thread(target=answer, args=(bus,), daemon=True).start()
        server.serve_tcp(listener)


if __name__ == "__main__":
    main()
