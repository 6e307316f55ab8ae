"""``fsw-cell design``: compute and verify the robust force controller, print JSON, plot.

The specification and the loop model come from ``force_controller.yaml`` (of ``--config-dir``,
default the package's config folder) with the ``--params-file`` files and ``--period`` on top;
the design is :func:`fsw_force_controller.design.design`, the plots
:func:`fsw_force_controller.verify.plot_design`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Sequence

from fsw_force_controller.design import default_config_dir, design, DesignSpec, spec_from_dir
from fsw_force_controller.loop_model import loop_params_from_dir, LoopParams
from fsw_force_controller.verify import plot_design
from launch_scripts.common.paramspec import load_params_file, specs


def main_design(argv: Sequence[str] | None = None) -> int:
    """``fsw-cell design``: compute, verify, print JSON, write plots. Returns 0 if all holds."""
    ap = argparse.ArgumentParser(prog='fsw-cell design', description='Robust force-controller '
                                 'design from specifications (thesis §5.5, App. C).')
    ap.add_argument('--config-dir', default=None, help='folder with force_controller.yaml')
    ap.add_argument('--period', type=float, default=None, help='RSI period [s] (0.004, 0.012)')
    ap.add_argument('--out-dir', default=None, help='write design_bode.png, design_step.png, '
                    'design.json here')
    ap.add_argument('--params-file', action='append', default=[],
                    help='extra params file(s) overriding force_controller.yaml, e.g. '
                    'force_controller_12ms.yaml')
    args = ap.parse_args(argv)
    cfg = Path(args.config_dir) if args.config_dir else default_config_dir()
    over: dict[str, Any] = {}
    for f in args.params_file:
        over.update(load_params_file(f, 'force_controller'))
    if args.period:
        over['rsi_period'] = args.period
    loop, notes = loop_params_from_dir(
        cfg, {k: v for k, v in over.items() if k in specs(LoopParams)})
    spec = spec_from_dir(cfg, {k: v for k, v in over.items() if k in specs(DesignSpec)})
    res = design(spec, loop)
    res.notes.extend(notes)
    text = res.to_json()
    print(text)
    if args.out_dir:
        plot_design(res, args.out_dir)
        (Path(args.out_dir) / 'design.json').write_text(text)
    return 0 if res.ok else 1
