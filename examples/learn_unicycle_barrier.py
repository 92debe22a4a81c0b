"""Learn and certify the barrier the unicycle shield ships with.

Learns a network barrier for the ``unicycle_obstacle`` problem (barr_4's vehicle with its turn
rate and speed as the inputs), proves it by branch and bound with ``{B >= 0}`` inside the domain
(``require_invariant``: the guarantee then holds for all time), re-checks it with 10^6 fresh
samples per condition, and writes the certificate to ``controllers/models/unicycle_barrier.json``,
where the ``unicycle-learned-barrier`` preset reads it (and re-proves it on load).

    python examples/learn_unicycle_barrier.py [--seed 0] [--out controllers/models/...]
"""

from __future__ import annotations

import argparse
import json

from rich.console import Console

from shield.cli.verify import certificate_row
from shield.envs.unicycle import CERTIFICATE
from shield.files import atomic_write
from verifiers.certify.certificate import certify
from verifiers.certify.problems.catalogue import problem


def main() -> None:
    """Certify and write the barrier."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="seed (0)")
    parser.add_argument("--out", default=str(CERTIFICATE), help="the certificate's JSON file")
    args = parser.parse_args()
    console = Console()
    with console.status("learning and proving the unicycle barrier...") as status:

        def show(text: str) -> None:
            status.update(f"unicycle barrier: {text}")

        certificate = certify(problem("unicycle_obstacle"), "bounds", seed=args.seed, progress=show,
                              require_invariant=True)  # fmt: skip
    if not certificate["certified"]:
        raise SystemExit("no certificate found; try another --seed")
    console.print(" | ".join(certificate_row(certificate)))
    atomic_write(args.out, json.dumps(certificate, indent=1))
    console.print(f"certificate written to {args.out}")


if __name__ == "__main__":
    main()
