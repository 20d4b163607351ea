"""The issue-16 training options of the Speck networks: periodic-exponential surrogate (against
sinabs), the firing-rate floor/ceiling term (against autograd of the explicit term), the membrane
floor, the c4 readout; each changes what it should and the chip still accepts the network."""

from __future__ import annotations

import pytest
import torch

import neuron_models as nm
from deployment.speck import check_model
from neuron_models import surrogates as sg
from neuron_models.functional import IFConfig, IFState, if_step
from spiking_attitude import models
from spiking_attitude.errors import InputError
from spiking_attitude.models.activity_bounds import bound_rate, rate_penalty

pytestmark = pytest.mark.usefixtures("one_torch_thread")

V = torch.linspace(-2.0, 5.0, 701, dtype=torch.float64)


@pytest.mark.parametrize("threshold", [1.0, 0.7, 2.5])
def test_periodic_exponential_equals_sinabs(threshold):
    pytest.importorskip("sinabs")
    from sinabs.activation.surrogate_gradient_fn import PeriodicExponential

    thr = torch.tensor(threshold, dtype=torch.float64)
    ours = sg.PeriodicExponential().derivative_at(V - thr, thr)
    theirs = PeriodicExponential()(V, thr)
    torch.testing.assert_close(ours, theirs, rtol=1e-12, atol=1e-12)


def test_periodic_exponential_peaks_at_every_count_step():
    """Written out: below thr exp(-|v - thr| / 0.5); above, twice the distance to the nearest multiple."""
    thr = torch.tensor(1.0, dtype=torch.float64)
    d = sg.PeriodicExponential().derivative_at(V - thr, thr)
    nearest = torch.where(V < 1.0, V - 1.0, 2 * (V - torch.floor(V + 0.5)))
    torch.testing.assert_close(d, torch.exp(-nearest.abs() / 0.5), rtol=1e-12, atol=1e-12)
    # the single exponential has no gradient left at three spikes in a step; the periodic one peaks
    assert float(sg.Exponential().derivative(torch.tensor(2.0))) < 0.04
    assert float(sg.PeriodicExponential().derivative_at(torch.tensor(2.0), torch.tensor(1.0))) == 1.0
    assert sg.by_name("periodic_exponential") == sg.PeriodicExponential()


def test_multi_spike_if_step_uses_the_threshold_aware_derivative():
    v0 = torch.tensor([2.9, 3.0, 0.4], dtype=torch.float64, requires_grad=True)
    config = IFConfig(spike="multi", surrogate=sg.PeriodicExponential(), detach_reset=True)
    spikes, _ = if_step(torch.zeros(3, dtype=torch.float64), IFState(v0), torch.tensor(1.0), config)
    assert spikes.tolist() == [2.0, 3.0, 0.0]
    (grad,) = torch.autograd.grad(spikes.sum(), v0)
    thr = torch.tensor(1.0, dtype=torch.float64)
    torch.testing.assert_close(grad, sg.PeriodicExponential().derivative_at(v0.detach() - thr, thr))


@pytest.mark.parametrize("rate", [0.001, 0.2, 3.0])
def test_rate_bounds_gradient_equals_the_explicit_term(rate):
    torch.manual_seed(0)
    x = (torch.rand(4, 8, 5, 5, dtype=torch.float64) * 2 * rate).requires_grad_(True)
    upstream = torch.randn_like(x)
    (injected,) = torch.autograd.grad((bound_rate(x, 0.01, 0.5, 3.0) * upstream).sum(), x)
    (explicit,) = torch.autograd.grad((x * upstream).sum() + rate_penalty(x, 0.01, 0.5, 3.0), x)
    torch.testing.assert_close(injected, explicit)
    inside = 0.01 < float(x.detach().mean()) < 0.5
    assert torch.equal(injected, upstream) == inside  # no term inside the bounds
    with torch.no_grad():
        assert bound_rate(x, 0.01, 0.5, 3.0) is x


def test_speck_options_reach_the_neurons_and_fit_the_chip():
    model = models.build(
        "speck",
        resolution="quarter",
        surrogate="periodic_exponential",
        min_v=-1.0,
        rate_bounds=(0.01, 0.5),
        rate_weight=1.0,
    )
    for layer in model.chip:
        assert isinstance(layer.neuron.config.surrogate, nm.PeriodicExponential)
        assert layer.neuron.config.min_v == -1.0
    assert model.rate_bounds == (0.01, 0.5) and check_model(model) == []
    default = models.build("speck", resolution="quarter")
    assert isinstance(default.chip[0].neuron.config.surrogate, nm.Exponential) and default.rate_bounds is None
    assert models.same_model(default.spec, {"name": "speck", "options": {"resolution": "quarter"}})


def test_rate_floor_pushes_a_silent_layer_to_fire():
    """Layers c1..c5 too quiet to fire: with the task loss weighted 0, only the rate floor gives a
    gradient, and it lowers c1's threshold (descent along d loss / d threshold > 0)."""
    torch.manual_seed(1)
    frames = torch.poisson(torch.full((4, 1, 2, 120, 160), 0.3))
    grads = {}
    for weight in (0.0, 10.0):
        torch.manual_seed(2)
        model = models.build("speck", resolution="quarter", rate_bounds=(0.05, 1.0), rate_weight=weight)
        with torch.no_grad():
            for layer in model.chip[1:]:
                layer.conv.weight.mul_(0.01)
        estimates, _ = model(frames, model.initial_state(1))
        (0.0 * estimates).sum().backward()
        grads[weight] = float(model.chip[1].neuron.threshold.grad)
    assert grads[0.0] == 0.0 and grads[10.0] > 0.0


def test_c4_readout_reads_512_counts_off_chip():
    model = models.build("speck", resolution="quarter", readout_layer="c4")
    assert len(model.chip) == 5 and model.readout.linear.in_features == 32 * 4 * 4
    assert check_model(model) == []
    estimates, state = model(torch.poisson(torch.full((3, 1, 2, 120, 160), 1.0)), model.initial_state(1))
    assert estimates.shape == (3, 1, 4) and state.v5.shape == (1, 0)


def test_bad_options_name_the_field():
    with pytest.raises(InputError, match="surrogate"):
        models.build("speck", surrogate="arctan")
    with pytest.raises(InputError, match="rate_bounds"):
        models.build("speck", rate_bounds=(0.5, 0.1))
    with pytest.raises(InputError, match="rate_weight"):
        models.build("speck", rate_weight=-1.0)
    with pytest.raises(InputError, match="readout_layer"):
        models.build("speck", readout_layer="c3")
