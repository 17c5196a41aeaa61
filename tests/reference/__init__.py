"""Numpy reference twins of the library's compiled kernels, used only by the tests.

Each module computes what a kernel of the library computes, independently (vectorised numpy,
no numba), so a test can check the two against each other.
"""
