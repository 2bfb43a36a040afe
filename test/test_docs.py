"""Every declared node parameter is in its YAML file and in the README's parameter tables."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from reactive_stepping.params import flatten_mapping, param_specs
from reactive_stepping.ros.planner_node import PlannerNodeParameters
from reactive_stepping.ros.stabilizer_node import StabilizerNodeConfig
from reactive_stepping.wholebody.stabilizer import StabilizerConfig
from sim_bridge.ros.bridge_node import BridgeConfig

REPO = Path(__file__).resolve().parent.parent
FOREIGN = ("planner.",)  # config/planner.yaml sections read by `reactive-stepping plan`


def _yaml_keys(name: str, node: str) -> set[str]:
    doc = yaml.safe_load((REPO / "config" / name).read_text())
    keys = set(flatten_mapping(doc[node]["ros__parameters"]))
    return {k for k in keys if not k.startswith(FOREIGN)}


@pytest.mark.parametrize(
    "file, node, in_yaml_and_readme, in_readme",
    [
        ("planner.yaml", "planner_node", (PlannerNodeParameters,), ()),
        # the in-process controller reads the same section as StabilizerConfig: the node's
        # own parameters keep their dataclass defaults there
        ("stabilizer.yaml", "stabilizer_node", (StabilizerConfig,), (StabilizerNodeConfig,)),
        ("sim_bridge.yaml", "sim_bridge_node", (BridgeConfig,), ()),
    ],
)
def test_every_parameter_is_in_its_yaml_file_and_the_readme(
    file: str, node: str, in_yaml_and_readme: tuple[type, ...], in_readme: tuple[type, ...]
) -> None:
    declared = {s.name for cfg in in_yaml_and_readme for s in param_specs(cfg)}
    missing_yaml = declared - _yaml_keys(file, node)
    assert not missing_yaml, f"config/{file} lacks {sorted(missing_yaml)}"
    readme = (REPO / "README.md").read_text()
    documented = declared | {s.name for cfg in in_readme for s in param_specs(cfg)}
    missing_doc = sorted(k for k in documented if f"| `{k}` |" not in readme)
    assert not missing_doc, f"README parameter tables lack {missing_doc}"
