"""A plugin from another distribution, found only through its entry point, with no YAML:
``peach-train encoder=<name>`` trains it. The encoder is the example of docs/writing_plugins.md."""

import json
import os
import re
import subprocess

from conftest import BIN, ROOT


def _doc_example() -> str:
    text = (ROOT / "docs" / "writing_plugins.md").read_text()
    return re.search(r"```python\n# my_pkg/my_encoder.py\n(.*?)```", text, re.S).group(1)


def test_entry_point_encoder_without_yaml_trains(tiny_data, tmp_path):
    site = tmp_path / "site"
    (site / "my_pkg").mkdir(parents=True)
    (site / "my_pkg" / "__init__.py").write_text("")
    (site / "my_pkg" / "my_encoder.py").write_text(_doc_example())
    dist = site / "my_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-pkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[peach.encoders]\nmean_points = my_pkg.my_encoder:MeanPointEncoder\n"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    run = tmp_path / "run"
    p = subprocess.run(
        [
            str(BIN / "peach-train"),
            "preset=tiny",
            "trainer.progress=false",
            "logger=csv",
            f"data_dir={tiny_data}",
            "encoder=mean_points",
            "aux=param",
            "+encoder.hparams.hidden=32",
            f"hydra.run.dir={run}",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    m = json.loads((run / "metrics.json").read_text())
    assert m["encoder"] == "mean_points" and m["n_params"]["encoder"] > 0
    assert m["test"]["param_mse"] is not None
