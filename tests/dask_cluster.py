"""A real Dask cluster on this computer: `dask scheduler` and `dask worker` processes on 127.0.0.1."""
import os
import socket
import subprocess
import sys

DASK = os.path.join(os.path.dirname(sys.executable), "dask")


def free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Cluster:
    """A scheduler and `workers` worker processes of one thread each, in `folder`."""

    def __init__(self, folder, workers, nanny=True):
        self.address = f"tcp://127.0.0.1:{free_port()}"
        common = {"cwd": folder, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.processes = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port",
                                            self.address.rsplit(":", 1)[1], "--no-dashboard"], **common)]
        self.processes += [subprocess.Popen([DASK, "worker", self.address, "--nthreads", "1", "--nworkers", "1",
                                             "--no-dashboard", "--host", "127.0.0.1",
                                             "--nanny" if nanny else "--no-nanny"], **common)
                           for _ in range(workers)]
        with self.client() as client:
            client.wait_for_workers(workers, timeout=120)

    def client(self):
        from dask.distributed import Client
        return Client(self.address, timeout="60s")

    def stop(self):
        for process in self.processes[::-1]:
            process.terminate()
        for process in self.processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
