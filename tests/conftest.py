"""Shared fixtures: one OpenCL context for the whole session (kernel builds are cached per
context and on disk)."""
import pytest


@pytest.fixture(scope="session")
def dctx():
    from vrlcl.cl import DeviceContext
    return DeviceContext()
