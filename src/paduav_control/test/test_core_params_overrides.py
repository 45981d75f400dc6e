"""``-p NAME:=VALUE`` parsing (core.params.parse_override): values read as ROS reads them."""

import math

import pytest

from paduav_control.core.params import ParamsError, parse_override


@pytest.mark.parametrize('text, value', [
    ('gains.k_p:=1', 1), ('gains.k_p:=1.5', 1.5), ('nodes.plant.latency_budget:=1e-06', 1e-06),
    ('a:=-2.5E+3', -2500.0), ('a:=.5e1', 5.0), ('a:=true', True), ('a:=[1.0, 2]', [1.0, 2]),
    ('a:=abc', 'abc'), ('a:=1e', '1e'),
])
def test_values_are_read_as_ros_reads_them(text, value):
    # GIVEN a -p override WHEN parsed THEN numbers in exponent form are numbers (YAML 1.1 alone
    # would read 1e-06 as a string) and everything else keeps its YAML type
    name, got = parse_override(text)
    assert name == text.split(':=')[0]
    assert got == value and type(got) is type(value)
    if isinstance(value, float):
        assert math.isfinite(got)


def test_an_override_without_assignment_is_refused_naming_it():
    with pytest.raises(ParamsError, match='gains.k_p: expected NAME:=VALUE'):
        parse_override('gains.k_p')


def test_the_taper_rule_names_the_layer_that_broke_it(tmp_path):
    # GIVEN the cross-key rule (force taper start below its end) broken by each kind of layer
    from paduav_control.core.params import load_params, load_tree
    from paduav_control.core.scenarios import parameter_layers
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    control: {force_taper_end_deg: 30.0}\n')
    # THEN a ParamsError (a ConfigError: every runner reports it in one line) names the layer
    # and both keys
    with pytest.raises(ParamsError, match=f'{bad}: control.force_taper_start_deg .45 deg. '
                                          'must be below control.force_taper_end_deg .30 deg.'):
        load_params(str(bad))
    with pytest.raises(ParamsError, match='-p: control.force_taper_start_deg .130 deg.'):
        load_tree(None, [('control.force_taper_start_deg', 130.0)])
    with pytest.raises(ParamsError, match=f'{bad}: control.force_taper_start_deg'):
        parameter_layers(None, [('file', str(bad))])
    with pytest.raises(ParamsError, match='my scenario: control.force_taper_start_deg'):
        load_tree(None, (), {'control': {'force_taper_start': 2.5}}, 'my scenario')
