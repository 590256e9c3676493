"""Convert agents of the first card schema (``ikgym.agent/1``: model.zip only) to data.

Run: ``python -m ikgym.benchmarks.rl.migrate --trust FOLDER [FOLDER ...]``.

This loads each folder's SB3 ``model.zip``, i.e. **unpickles it, which runs any code it
carries**: do it only for folders you trained yourself (``--trust`` says so). It then writes
``policy.safetensors`` and a card of the current schema beside it (the old card's fields kept),
after which ``ikgym bench`` scores the agent without ever opening ``model.zip`` again.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ...fitting.files import write_atomic
from .agents import (
    ALGOS,
    CARD,
    MODEL,
    SCHEMA,
    WEIGHTS,
    check_card,
    read_bounded,
    require_rl,
    sha256_bytes,
)
from .weights import policy_spec, weights_bytes

OLD_SCHEMA = "ikgym.agent/1"


def migrate(folder) -> dict:
    """Write ``policy.safetensors`` and a current card for the trusted agent in ``folder``."""
    sb3 = require_rl()
    folder = Path(folder)
    card = json.loads(read_bounded(folder / CARD, 1 << 24, CARD))
    if not isinstance(card, dict) or card.get("schema") != OLD_SCHEMA:
        raise ValueError(f"{folder / CARD} is not a card of schema {OLD_SCHEMA!r}")
    data = read_bounded(folder / MODEL, 1 << 28, MODEL)
    if sha256_bytes(data) != card.get("model_sha256"):
        raise ValueError(f"{folder / MODEL} does not match its card")
    import io

    model = getattr(sb3, ALGOS[card["algo"]]).load(io.BytesIO(data), device="cpu")
    weights = weights_bytes(model.policy)
    new = {**card, "schema": SCHEMA, "inverse": "ej", "policy": policy_spec(model, card["algo"]),
           "weights_file": WEIGHTS, "weights_sha256": sha256_bytes(weights)}
    check_card(new)
    write_atomic(folder / WEIGHTS, weights)
    write_atomic(folder / CARD, json.dumps(new, indent=2) + "\n")
    return new


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ikgym.benchmarks.rl.migrate",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("folders", nargs="+")
    p.add_argument("--trust", action="store_true",
                   help="required: these model.zip files are yours (loading runs their code)")
    args = p.parse_args(argv)
    if not args.trust:
        p.exit(2, f"{p.prog}: error: loading model.zip runs the code it carries; pass --trust "
                  f"if you trained these agents yourself\n")
    for folder in args.folders:
        try:
            card = migrate(folder)
        except (ValueError, OSError) as err:
            print(f"{p.prog}: error: {folder}: {err}", file=sys.stderr)
            return 2
        print(f"{folder}: wrote {WEIGHTS} and a {card['schema']} card")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
