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
