"""Fig 2: necking of a stretched hexagonal strip — snapshots coloured by sigma_xx and the
stress-stretch curve with its four stages. Usage: python examples/fig2_necking.py [--out DIR]
(any `tissue stretch` option works, e.g. --length 12 --width 5 for a quick look)."""

import sys

from tissue.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    if "--out" not in args:
        args += ["--out", "figures/fig2"]
    sys.exit(main(["stretch", *args]))
