import os

# A call of the built kernels with other types than conformap._kernels.SIGNATURES raises instead of
# going quietly to numba's JIT: every call the tests make must fit (see conformap._aot).
os.environ.setdefault("CONFORMAP_KERNELS_STRICT", "1")
