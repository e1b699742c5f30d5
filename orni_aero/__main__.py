# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""``orni-aero`` and ``python -m orni_aero``: the command line. Guarded, so
that a campaign's worker processes (spawned: they import this module as
``__mp_main__``) do not run the command again."""

import os
import signal
import sys

# BLAS on one thread, before numpy loads it (a variable the user set wins),
# as Dask's workers run it: the command's matrices are small (a six-variable
# SLSQP), its parallelism is processes (--jobs, --scheduler), and SLSQP's
# LAPACK calls round differently on two threads than on one, so only this
# way is the optimizer's answer here the one a fleet gives, to the last bit.
for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

# Ctrl-C while the command still loads (a second on a slow machine) is the
# same 130 as one in main(), not an import's traceback: nothing has started
# that needs an orderly end, and a KeyboardInterrupt inside numpy's import
# would come out as an ImportError instead.
signal.signal(signal.SIGINT, lambda _signum, _frame: os._exit(130))
from orni_aero.cli import main  # noqa: E402 - after the variables above

signal.signal(signal.SIGINT, signal.default_int_handler)

if __name__ == "__main__":
    sys.exit(main())
