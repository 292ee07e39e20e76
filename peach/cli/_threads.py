"""Pin BLAS/OpenMP pools to one thread before numpy loads (set only where the user did not).

One process per trajectory at one thread each ran both cores at full speed; letting BLAS
spawn threads inside each worker oversubscribes the machine.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
