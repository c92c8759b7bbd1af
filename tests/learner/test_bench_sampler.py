"""haql-robot-bench's per-node CPU sampler (``ChildCpuSampler``) names children by the script they run."""

import subprocess
import sys
import time


def test_a_child_seen_before_exec_is_named_by_the_script_it_then_runs(tmp_path):
    from haql_learner.cli.bench import ChildCpuSampler

    script = tmp_path / "spinner"
    script.write_text("import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3:\n    pass\n")
    with ChildCpuSampler(period=0.02) as cpu:
        # A preexec_fn runs in the forked child before exec: meanwhile /proc shows this process's command line.
        p = subprocess.Popen([sys.executable, str(script)], preexec_fn=lambda: time.sleep(0.3))
        p.wait()
        time.sleep(0.1)
    names = cpu.per_name()
    assert names.get("spinner", 0.0) > 0.1, names
