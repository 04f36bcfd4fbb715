"""Seeing the robot: recordings (MCAP), replay, a live Foxglove server, the web dashboard, videos.

Roles, one module each:

- :mod:`~mios.viz.tap` — the loop-thread side: a ring buffer that one cycle hook fills with the
  published state and the world poses of every body (a few µs, no allocation, no I/O);
- :mod:`~mios.viz.frames` — pure maths: MuJoCo poses to Foxglove transforms;
- :mod:`~mios.viz.recorder` — one MCAP file per task, written by its own thread from the tap;
- :mod:`~mios.viz.live` — the live Foxglove WebSocket server (``mios serve --foxglove PORT``);
- :mod:`~mios.viz.reading` — reading recordings back (``mcap`` + ``mcap-protobuf-support``);
- :mod:`~mios.viz.replay`, :mod:`~mios.viz.render`, :mod:`~mios.viz.resim` — ``mios replay``,
  ``mios render`` and the determinism check (re-simulation from a recording's start state);
- :mod:`~mios.viz.seed`, :mod:`~mios.viz.task_source` — every task's re-simulation seed, kept in
  the daemon's memory, and reading it back (``mios render --task`` of a task never recorded);
- :mod:`~mios.viz.dashboard` — the web dashboard served by plain HTTP GET on the websocket port.
"""
