"""The compiled kernels (numba, built ahead of time where it can be) and their build."""
