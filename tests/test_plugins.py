"""Every registered plugin builds, runs forward and backward, and survives save/load.

Parametrised over the registries, so a newly registered plugin is tested automatically.
"""

import io

import pytest
import torch

from peach.data.random_batch import random_task_batch
from peach.interfaces import Aggregator, AuxLoss, ContextEncoder, ModelSpec, Simulator
from peach.registry import AGGREGATORS, AUX_LOSSES, ENCODERS, SIMULATORS

SPEC = ModelSpec(dim=2, n_params=2, n_frames=8, n_observed=4, n_points=32, latent_dim=16)


def _roundtrip(module: torch.nn.Module, rebuild, run):
    buf = io.BytesIO()
    torch.save(module.state_dict(), buf)
    buf.seek(0)
    fresh = rebuild()
    fresh.load_state_dict(torch.load(buf, weights_only=True))
    module.eval()
    fresh.eval()
    torch.manual_seed(0)
    a = run(module)
    torch.manual_seed(0)
    b = run(fresh)
    for x, y in zip(a, b, strict=True):
        torch.testing.assert_close(x, y)


def _grads_flow(module: torch.nn.Module):
    missing = [n for n, p in module.named_parameters() if p.requires_grad and p.grad is None]
    assert not missing, f"no gradient reached {missing}"


@pytest.mark.parametrize("name", ENCODERS.names())
def test_encoder(name):
    cls = ENCODERS.get(name)
    assert issubclass(cls, ContextEncoder)
    batch = random_task_batch(SPEC, batch_size=2, n_context=3)
    enc = cls(SPEC)
    out = enc(batch)
    if not enc.provides_latent:
        assert out.latents is None
        return
    assert out.latents.shape == (2, 3, enc.latent_dim)
    assert torch.isfinite(out.latents).all()
    if any(p.requires_grad for p in enc.parameters()):  # the Oracle has nothing to learn
        out.latents.square().sum().backward()
        _grads_flow(enc)
    _roundtrip(enc, lambda: cls(SPEC), lambda m: [m(batch).latents])


@pytest.mark.parametrize("name", AGGREGATORS.names())
def test_aggregator(name):
    cls = AGGREGATORS.get(name)
    assert issubclass(cls, Aggregator)
    agg = cls(SPEC)
    lat = torch.randn(2, 3, 16, requires_grad=True)
    mask = torch.tensor([[True, True, False], [True, True, True]])
    out = agg(lat, mask)
    assert out.shape == (2, 16)
    out.square().sum().backward()
    assert lat.grad is not None
    _grads_flow(agg)
    _roundtrip(agg, lambda: cls(SPEC), lambda m: [m(lat.detach(), mask)])


@pytest.mark.parametrize("latent_dim", [0, 16])
@pytest.mark.parametrize("name", SIMULATORS.names())
def test_simulator(name, latent_dim):
    cls = SIMULATORS.get(name)
    assert issubclass(cls, Simulator)
    batch = random_task_batch(SPEC, batch_size=2, n_context=2)
    sim = cls(SPEC, latent_dim=latent_dim)
    latent = torch.randn(2, latent_dim, requires_grad=True) if latent_dim else None
    pred = sim.rollout(batch.target, latent)
    assert pred.shape == batch.target.mesh_pos.shape
    nt = batch.target.node_type
    torch.testing.assert_close(
        pred[:, :, nt[0] == 1],
        batch.target.mesh_pos[:, :1, nt[0] == 1].expand_as(pred[:, :, nt[0] == 1]),
    )
    torch.testing.assert_close(pred[:, :, nt[0] == 2], batch.target.mesh_pos[:, :, nt[0] == 2])
    loss = sim.training_loss(batch.target, latent)
    loss.backward()
    _grads_flow(sim)
    if latent is not None:
        assert latent.grad is not None and latent.grad.abs().sum() > 0
    lat = latent.detach() if latent is not None else None
    _roundtrip(
        sim, lambda: cls(SPEC, latent_dim=latent_dim), lambda m: [m.rollout(batch.target, lat)]
    )


def _token_encoder():
    for n in ENCODERS.names():
        enc = ENCODERS.get(n)(SPEC)
        if enc.consumes == "points" and enc.provides_latent:
            return enc
    pytest.skip("no point-cloud encoder registered")


@pytest.mark.parametrize("name", AUX_LOSSES.names())
def test_aux_loss(name):
    cls = AUX_LOSSES.get(name)
    assert issubclass(cls, AuxLoss)
    batch = random_task_batch(SPEC, batch_size=2, n_context=3)
    enc = _token_encoder()
    kw = {k: getattr(enc, k) for k in ("tau", "token_dim") if hasattr(enc, k)}
    import inspect

    params = inspect.signature(cls.__init__).parameters
    kw = {k: v for k, v in kw.items() if k in params}
    aux = cls(SPEC, latent_dim=enc.latent_dim, **kw)
    out = enc(batch)
    latent = out.latents.mean(1)
    loss = aux(out, latent, batch)
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    _grads_flow(aux)
    enc.eval()
    out = enc(batch)
    _roundtrip(
        aux,
        lambda: cls(SPEC, latent_dim=enc.latent_dim, **kw),
        lambda m: [m(out, out.latents.mean(1), batch)],
    )


# where a config deliberately differs from its class default (the comment in the YAML says why)
CONFIG_OVERRIDES_CLASS_DEFAULT = {
    ("simulator", "mango", "normalize_inputs"),
    ("simulator", "mango", "output_scale"),
}


@pytest.mark.parametrize("group", ["encoder", "aggregator", "simulator"])
def test_config_literals_match_the_class_defaults(group):
    """A knob the YAML spells out (so that ``encoder.hparams.tau=8`` needs no ``+``) holds the
    class default, so building a plugin in Python and from the config give the same model."""
    import inspect

    import yaml

    from peach.paths import conf_dir
    from peach.registry import AGGREGATORS, ENCODERS, SIMULATORS

    registry = {"encoder": ENCODERS, "aggregator": AGGREGATORS, "simulator": SIMULATORS}[group]
    checked = 0
    for path in sorted((conf_dir() / group).glob("*.yaml")):
        doc = yaml.safe_load(path.read_text())
        params = inspect.signature(registry.get(doc["name"])).parameters
        for key, value in (doc.get("hparams") or {}).items():
            if isinstance(value, str) and "${" in value:
                continue  # bound to the size table
            if (group, doc["name"], key) in CONFIG_OVERRIDES_CLASS_DEFAULT:
                continue
            assert key in params, f"{path}: {key} is not a parameter of {doc['name']}"
            default = params[key].default
            default = list(default) if isinstance(default, tuple) else default
            assert value == default, f"{path}: {key} = {value!r}, class default {default!r}"
            checked += 1
    assert checked or group == "aggregator"
