"""Fig 5b / 6b of the paper from the constitutive model: Eq 20 with the Maxwell line of Eq 21.

    python examples/fig5_fig6_theory.py --kappa 0.16 --chi 3.7 --d-t 0.1 --out figures/fig6b_theory.png

Prints the necking prediction (Section 4.2) and saves the stress-stretch curve with the two
equal-area lobes shaded; the second branch of Eq 20 as printed in the paper is overlaid dashed
(docs/theory.md explains why the default, solid branch differs from it).
"""

from __future__ import annotations

import argparse
import pathlib

from tissue import plotting, theory


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kappa", type=float, default=0.16, help="rigidity ratio K_P/(K_A A0) (default 0.16)")
    parser.add_argument("--chi", type=float, default=3.7, help="shape index P0/sqrt(A0) (default 3.7)")
    parser.add_argument("--d-t", type=float, default=0.1, help="T1 threshold edge length (default 0.1)")
    parser.add_argument(
        "--branch", choices=theory.BRANCHES, default="derived", help="second branch of Eq 20 (default: derived)"
    )
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("figures/fig6b_theory.png"))
    args = parser.parse_args()

    try:
        pred = theory.necking(args.kappa, args.chi, args.d_t, args.branch)
        for key, value in pred.as_dict().items():
            print(f"{key:>12} = {value}")
    except theory.TheoryError as err:
        print(f"no necking prediction: {err}")

    fig = plotting.figure(figsize=(5.0, 3.8), layout="constrained")
    plotting.constitutive(
        args.kappa, args.chi, args.d_t, ax=fig.subplots(), branch=args.branch, show_printed=args.branch == "derived"
    )
    plotting.save(fig, args.out)
    print(f"saved {args.out}")


if __name__ == "__main__":
    main()
