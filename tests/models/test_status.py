import pytest
import torch

from prodrive.models.ego_mlp import EgoMLPConfig, EgoStatusMLP
from prodrive.models.status import STATUS_INPUTS, hidden_entries, hide_status


def test_each_ablation_hides_the_named_entries_in_both_layouts():
    assert hidden_entries("ego_mlp", "no_acceleration") == (2, 3)
    assert hidden_entries("transfuser", "no_acceleration") == (6, 7)
    assert hidden_entries("ego_mlp", "no_lateral_acceleration") == (3,)
    assert hidden_entries("transfuser", "no_longitudinal_acceleration") == (6,)
    assert hidden_entries("ego_mlp", "no_command") == (4, 5, 6, 7)
    assert hidden_entries("transfuser", "no_command") == (0, 1, 2, 3)
    status = torch.arange(1.0, 17.0).view(2, 8)
    assert hide_status(status, "ego_mlp", "full") is status
    for name in STATUS_INPUTS:
        for layout in ("ego_mlp", "transfuser"):
            out = hide_status(status, layout, name)
            idx = list(hidden_entries(layout, name))
            kept = [i for i in range(8) if i not in idx]
            assert torch.all(out[:, idx] == 0) and torch.equal(out[:, kept], status[:, kept])
    assert status[0, 0] == 1.0  # the input is not modified
    with pytest.raises(ValueError, match="status_inputs"):
        hidden_entries("ego_mlp", "no_speed")
    with pytest.raises(ValueError, match="status_inputs"):
        EgoMLPConfig(status_inputs="no_speed")


def test_a_model_that_hides_the_acceleration_does_not_respond_to_it():
    torch.manual_seed(0)
    x = torch.randn(4, 8)
    y = x.clone()
    y[:, 2:4] += 3.0  # another acceleration
    blind = EgoStatusMLP(EgoMLPConfig(hidden_dim=16, status_inputs="no_acceleration"))
    seeing = EgoStatusMLP(EgoMLPConfig(hidden_dim=16))
    seeing.load_state_dict(blind.state_dict())
    assert torch.equal(blind(x), blind(y))
    assert not torch.allclose(seeing(x), seeing(y))
    z = x.clone()
    z[:, 0] += 3.0  # another speed still changes the plan
    assert not torch.allclose(blind(x), blind(z))


def test_transfuser_hides_the_acceleration_of_its_status_token():
    import sys
    from pathlib import Path

    from prodrive.models.prodrive_config import prodrive_config
    from prodrive.models.transfuser_model import TransfuserModel, transfuser_config

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from bench_model import batch  # random inputs of the preset's shapes

    torch.manual_seed(0)
    feats, _, _ = batch(prodrive_config("ci"), 2, "cpu")
    model = TransfuserModel(transfuser_config("ci", status_inputs="no_acceleration")).eval()
    other = {**feats, "env_status": feats["env_status"].clone()}
    other["env_status"][:, 6:8] += 2.0
    with torch.no_grad():
        assert torch.equal(model(feats)["trajectory"], model(other)["trajectory"])
