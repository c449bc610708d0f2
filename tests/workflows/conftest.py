"""Fixtures of the workflow tests."""
import pytest

from dask_cluster import DaskCluster


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A scheduler and two single-threaded workers, for the tests of one module."""
    cluster = DaskCluster(tmp_path_factory.mktemp("dask"))
    try:
        yield cluster.start(n_workers=2)
    finally:
        cluster.stop()
