"""provenance() records the host and library versions without starting MPI or Numba; the
version comes from the package metadata and `spvmpi --version` prints it."""
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _py(code):
    env = dict(os.environ)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_provenance_fields_without_side_effects():
    code = ("import sys, json, numpy, scipy, h5py, platform; from spvmpi.provenance import provenance; "
            "p = provenance(); "
            "assert 'numba' not in sys.modules and 'mpi4py.MPI' not in sys.modules, 'imported'; "
            "assert p['numpy_version'] == numpy.__version__ and p['scipy_version'] == scipy.__version__; "
            "assert p['h5py_version'] == h5py.__version__; "
            "assert p['python_version'] == platform.python_version(); "
            "print(json.dumps(p))")
    import json

    p = json.loads(_py(code))
    assert p["host"] and p["numba_version"] and p["mpi_size"] == 1
    assert all(isinstance(v, (str, int, type(None))) for v in p.values())


def test_provenance_reads_an_initialised_mpi():
    code = ("from mpi4py import MPI; from spvmpi.provenance import provenance; p = provenance(); "
            "assert p['mpi_size'] == MPI.COMM_WORLD.Get_size() == 1; "
            "assert p['mpi_library'] == MPI.Get_library_version().strip().splitlines()[0]; "
            "print(p['mpi_library'])")
    assert _py(code)


def test_version_option():
    import spvmpi

    out = _py("import sys; from spvmpi.cli import main; sys.exit(main(['--version']))")
    assert out == f"spvmpi {spvmpi.__version__}"
