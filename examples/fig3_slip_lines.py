"""Fig 3: during neck propagation the T1s line up along oblique slip lines at the neck front,
where the shear stress tau = sigma_xy concentrates. Runs the tensile test (same options as
`tissue stretch`) and draws only Fig 3. Usage: python examples/fig3_slip_lines.py [--out DIR]"""

import argparse
from pathlib import Path

from tissue import plotting, uniaxial_stretch

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--length", type=float, default=30.0)
    p.add_argument("--width", type=float, default=10.0)
    p.add_argument("--chi", type=float, default=3.7)
    p.add_argument("--kappa", type=float, default=0.16)
    p.add_argument("--out", type=Path, default=Path("figures/fig3_slip_lines.png"))
    a = p.parse_args()
    result = uniaxial_stretch(
        length=a.length,
        width=a.width,
        chi=a.chi,
        kappa=a.kappa,
        progress=True,
        snapshot_stretches=(1.6, 1.7, 1.8, 1.9, 2.0),
    )
    plotting.fig3(result, a.out)
    print(a.out)
