"""The published held-out study's rows, recomputed from its units by the current protocol.

``python -m ikgym.benchmarks.studies.heldout_rows --out FOLDER`` reads the published
``heldout.json`` (``--against``, default ``docs/results``), keeps every unit, label and cost as
it is, and recomputes each set's rows with :func:`~..rl.heldout.summarise` (its guard margin,
fallback chain and best amortised model, :data:`~..rl.heldout.GUARD_MARGIN`,
:data:`~..rl.heldout.FALLBACKS`, :data:`~..rl.heldout.BEST_AMORTIZED`). Nothing is run: the
guard reads each unit's own rehearsal cycle, and every fallback's units are in the file.
``meta["rows"]`` of each robot records the command and the commit; publish the folder with
:mod:`.publish` (``--run FOLDER``).
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

from ...fitting.files import write_atomic
from ..protocol import statistics
from ..provenance import command_line, commit
from ..rl import heldout as H

PUBLISHED = Path(__file__).resolve().parents[2] / "docs" / "results"


def recompute(entry: dict, robot: str, command: str) -> dict:
    """One robot's entry with its rows recomputed and the protocol's choices in its meta."""
    out = copy.deepcopy(entry)
    for data in out["sets"].values():
        data["rows"] = json.loads(json.dumps(H.summarise(
            data["per_path"], H.methods_of(data), statistics.path_replicates(data["paths"]),
            H.GUARD_MARGIN[robot], H.BEST_AMORTIZED[robot])))
    out["meta"].update(guard_margin=H.GUARD_MARGIN[robot], fallbacks=list(H.FALLBACKS),
                       best_amortized=H.BEST_AMORTIZED[robot],
                       rows={"command": command, "commit": commit()})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="folder to write heldout.json to")
    p.add_argument("--against", default=str(PUBLISHED),
                   help="folder of the published heldout.json")
    args = p.parse_args(argv)
    command = command_line("ikgym.benchmarks.studies.heldout_rows", argv)
    results = json.loads((Path(args.against) / "heldout.json").read_text())
    if results.get("schema") != H.PROTOCOL:
        p.error(f"{Path(args.against) / 'heldout.json'} is not of schema {H.PROTOCOL}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    merged = {k: v if k == "schema" else recompute(v, k, command) for k, v in results.items()}
    write_atomic(out / "heldout.json", json.dumps(merged, indent=1) + "\n")
    print(f"rows of {', '.join(k for k in merged if k != 'schema')} recomputed", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
