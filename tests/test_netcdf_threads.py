"""Branch files read and written from several threads of one process at once (the stages of
``shimmylab paper`` run in threads): the netCDF-C and HDF5 libraries are not thread-safe, so
every call into them must hold the one lock xarray holds too."""

import threading

import numpy as np

from shimmylab.analyses.one_param import equilibrium_branch
from shimmylab.results import load_branches, save_branches


def test_threads_read_and_write_branch_files_at_once(tmp_path) -> None:
    branch = equilibrium_branch(Fz=150e3)
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(15):
                path = save_branches(tmp_path / f"t{k}-{i}.nc", [branch, branch])
                back = load_branches(path)
                assert len(back) == 2
                np.testing.assert_array_equal(back[1]["V"], branch["V"])
        except BaseException as err:  # (reported below, in the test's thread)
            errors.append(err)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
