"""``--rt`` for the bench scripts: run at real-time priority, a quiet machine for the figures.

On a machine shared with other jobs, every DDS hop waits for a core: the figures then measure
the load more than the code (nice does not help: the other jobs' process groups keep their
share). ``--rt`` puts the script -- and every process it starts, which inherit it -- under
SCHED_FIFO priority 1: it runs whenever it is ready, as on an idle machine. It needs root (or
CAP_SYS_NICE); the scripts run for seconds and wait most of the time, but they do take the
cores from other work while they run.
"""

import os
import sys

__all__ = ['add_rt_argument', 'apply_rt']


def add_rt_argument(parser) -> None:
    """Add ``--rt`` to an argparse parser."""
    parser.add_argument('--rt', action='store_true',
                        help='run at real-time priority (SCHED_FIFO 1; root): the figures of '
                             'an idle machine on a shared one')


def apply_rt(enabled: bool) -> str:
    """Switch this process to SCHED_FIFO 1 if ``enabled``; return a note for the output."""
    if not enabled:
        return 'normal priority (shared machine: load average ' + ', '.join(
            f'{v:.1f}' for v in os.getloadavg()) + ')'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (PermissionError, OSError) as exc:
        sys.exit(f'--rt: cannot switch to SCHED_FIFO ({exc}); run as root or without --rt')
    return 'real-time priority (--rt: SCHED_FIFO 1, as on an idle machine; load average ' + \
        ', '.join(f'{v:.1f}' for v in os.getloadavg()) + ')'
