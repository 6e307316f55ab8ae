"""Write the reference bag the tests replay: ``bags/short_weld_reference/``.

The first 10 s of the ``short_weld`` scenario in lockstep (approach, plunge, dwell and 1.6 s of
force-controlled welding), recording only what a force-controller replay needs plus the force
and depth for a look at it. Run from the repository root: ``.venv/bin/python
bags/make_reference_bag.py``; commit the result.
"""

from __future__ import annotations

from pathlib import Path
import shutil

from launch_scripts.app.run import run_scenario

TOPICS = ['/clock', '/ft_sensor/wrench', '/fsw/force_reference', '/fsw/force_control_enable',
          '/fsw/fault', '/rsi/correction', '/fsw/wrench', '/fsw/plunge_depth', '/fsw/phase']


def main() -> None:
    out = Path(__file__).resolve().parent / 'short_weld_reference'
    shutil.rmtree(out, ignore_errors=True)
    # The plant's reference engine (Pinocchio): the committed bag was recorded with it before
    # the compiled engine existed and is reproduced by this script byte for byte.
    result = run_scenario('short_weld', mode='lockstep', duration=10.0, out=out, report=False,
                          topics=TOPICS, overrides=['robot_plant.engine:=pinocchio'])
    for junk in ('logs', 'summary.json', 'node_stats.json'):
        path = out / junk
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)
    print(f'wrote {result.bag}: {result.recorded}')


if __name__ == '__main__':
    main()
