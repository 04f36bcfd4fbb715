"""The daemon's viewing parts (robot-process side): the tap, the recorder, the live server.

:func:`start_viz` is called once by the daemon after the loop, the engine and memory exist. The
tap's cycle hook costs one attribute read per cycle while nothing records and no live server
runs (``scripts/bench_record.py`` measures it on and off).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from mios.config import DaemonConfig

log = logging.getLogger("mios.viz")


def default_record_dir(config: DaemonConfig) -> Path:
    """Where ``start_task {record: true}`` writes without ``--record DIR``: ``<data dir>/recordings``."""
    from mios.memory import default_data_dir

    base = Path(config.data_dir) if config.data_dir else Path(default_data_dir(config.name))
    return base / "recordings"


class Viz:
    def __init__(self, tap: Any, recorder: Any, live: Any, seeds: Any = None) -> None:
        self.tap, self.recorder, self.live, self.seeds = tap, recorder, live, seeds

    def close(self) -> None:
        if self.seeds is not None:
            self.seeds.close()
        if self.recorder is not None:
            self.recorder.close()
        if self.live is not None:
            self.live.close()


def start_viz(config: DaemonConfig, runner: Any, body: Any, engine: Any, memory: Any) -> Viz | None:
    from mios.viz.seed import StartSeeds

    # every task's re-simulation seed, into memory (mios render --task renders unrecorded tasks)
    seeds = StartSeeds(body, engine, memory, robot=config.name, mode=config.mode)
    seeds.start()
    try:
        from mios.viz.recorder import Recorder
        from mios.viz.tap import StateTap
    except ImportError as exc:  # the viz extra is not installed: no recordings, say so once
        if config.record_dir is not None or config.foxglove_port is not None:
            from mios.errors import ConfigError

            raise ConfigError(
                f"--record/--foxglove need the viz extra (pip install mios[viz]): {exc}"
            ) from None
        log.info("recordings unavailable (%s)", exc)
        return Viz(None, None, None, seeds)
    tap = StateTap(body)
    runner.on_cycle.append(tap.on_cycle)
    out = Path(config.record_dir) if config.record_dir else default_record_dir(config)
    recorder = Recorder(
        runner,
        body,
        engine,
        memory,
        out,
        record_all=config.record_dir is not None,
        robot=config.name,
        tap=tap,
        seeds=seeds,
    )
    recorder.start()
    live = None
    if config.foxglove_port is not None:
        from mios.viz.live import LiveServer

        # the Foxglove protocol has no authentication: loopback only, whatever the daemon binds
        # (reach it from elsewhere through a tunnel, e.g. ssh -L PORT:127.0.0.1:PORT)
        live = LiveServer(tap, "127.0.0.1", config.foxglove_port, name=config.name)
        live.start()
    return Viz(tap, recorder, live, seeds)
