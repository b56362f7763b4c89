"""The dask-jobqueue SLURM recipe of docs/batch.md, end to end, with stand-ins for ``sbatch`` and
``scancel``: each "job" runs dask-jobqueue's own job script on this machine, so the workers are
started exactly as a SLURM node would start them. The batch they render is byte-identical to
the local path. (What this cannot show: a real SLURM scheduler's queueing and node allocation.)"""

import json
import os
import sys
import textwrap

import pytest
from batch_helpers import output_digests, write_sweep

from lenssim.batch import run_batch

dask_jobqueue = pytest.importorskip("dask_jobqueue")
distributed = pytest.importorskip("distributed")


def fake_slurm(bin_dir, log_dir):
    """``sbatch JOB.sh`` runs a copy of the script in its own session (job id = its pid);
    ``scancel ID`` ends that session."""
    bin_dir.mkdir(parents=True)
    (bin_dir / "sbatch").write_text(
        textwrap.dedent(f"""\
        #!/bin/bash
        cp "$1" "{log_dir}/job.$$.sh"  # dask-jobqueue deletes its script once sbatch returns
        setsid bash "{log_dir}/job.$$.sh" > "{log_dir}/job.$$.log" 2>&1 < /dev/null &
        echo "Submitted batch job $!"
        """)
    )
    (bin_dir / "scancel").write_text(
        textwrap.dedent("""\
        #!/bin/bash
        for job in "$@"; do kill -TERM -- "-$job" 2>/dev/null || kill -TERM "$job" 2>/dev/null; done
        exit 0
        """)
    )
    for name in ("sbatch", "scancel"):
        (bin_dir / name).chmod(0o755)


def test_slurm_recipe_renders_the_same_files(tmp_path, monkeypatch):
    fake_slurm(tmp_path / "bin", tmp_path)
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    sweep_file = write_sweep(tmp_path / "in")
    local = tmp_path / "local"
    assert run_batch(sweep_file, local, progress="none").exit_code == 0

    # the documented recipe, sized for this machine: 2 jobs of 1 core
    cluster = dask_jobqueue.SLURMCluster(
        queue="compute",
        cores=1,
        processes=1,
        memory="2GB",
        walltime="00:10:00",
        job_script_prologue=["export DRJIT_NUM_THREADS=1"],
        python=sys.executable,
        interface="lo",
        scheduler_options={"dashboard_address": ":0"},
    )
    try:
        script = cluster.job_script()
        assert "#SBATCH -p compute" in script and "export DRJIT_NUM_THREADS=1" in script
        cluster.scale(jobs=2)
        with distributed.Client(cluster) as client:
            client.wait_for_workers(2, timeout=120)
        res = run_batch(sweep_file, tmp_path / "slurm", scheduler=cluster.scheduler_address, progress="none")
    finally:
        cluster.close()
    assert res.exit_code == 0 and res.ok == 12
    assert output_digests(tmp_path / "slurm") == output_digests(local)
    workers = {json.loads(line)["worker"] for line in (tmp_path / "slurm" / "manifest.jsonl").read_text().splitlines()}
    assert len(workers) == 2 and not any(w.endswith(f":{os.getpid()}") for w in workers)
