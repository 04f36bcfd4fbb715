"""Generate the checked-in gRPC/protobuf stubs in ``mios/interface/pb`` from ``proto/mios/v1``.

    python -m mios.interface.protogen [OUT_DIR]

protoc names imports after the proto path (``from mios.v1 import agent_pb2``); the stubs live in
``mios.interface.pb``, so those imports are rewritten. The descriptors keep their proto names
(``mios/v1/agent.proto``, package ``mios.v1``), which is what reflection shows.
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

from mios.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
PROTO_DIR = ROOT / "proto"
PB_DIR = Path(__file__).resolve().parent / "pb"
PROTOS = ("mios/v1/agent.proto", "mios/v1/telemetry.proto", "mios/v1/learning.proto")
_IMPORT = re.compile(r"^from mios\.v1 import (\w+_pb2)", re.MULTILINE)


def generate(out_dir: Path = PB_DIR, proto_dir: Path = PROTO_DIR) -> list[Path]:
    """Run protoc (grpc_tools) and write the stubs into ``out_dir``; returns the written files."""
    from grpc_tools import protoc  # dev dependency

    written: list[Path] = []
    with tempfile.TemporaryDirectory() as tmp:
        args = ["protoc", f"-I{proto_dir}", f"--python_out={tmp}", f"--pyi_out={tmp}"]
        args += [f"--grpc_python_out={tmp}"]
        args += [str(proto_dir / p) for p in PROTOS]
        rc = protoc.main(args)
        if rc != 0:
            raise ConfigError(f"protoc failed with exit code {rc} for {PROTOS}")
        out_dir.mkdir(parents=True, exist_ok=True)
        for src in sorted((Path(tmp) / "mios" / "v1").glob("*.py*")):
            text = _IMPORT.sub(r"from mios.interface.pb import \1", src.read_text())
            dst = out_dir / src.name
            dst.write_text(text)
            written.append(dst)
    init = out_dir / "__init__.py"
    init.write_text(
        '"""Generated protobuf/gRPC stubs (mios.v1); regenerate: python -m mios.interface.protogen."""\n'
    )
    written.append(init)
    return written


if __name__ == "__main__":
    for path in generate(Path(sys.argv[1]) if len(sys.argv) > 1 else PB_DIR):
        print(path)
