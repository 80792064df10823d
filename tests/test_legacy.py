"""The table of renamed result keys: an old result maps onto the new names at every depth, command by command,
values untouched but an old parameter name."""

from drillnes import legacy


def test_upgrade_renames_a_commands_old_keys_at_every_depth_and_leaves_values_alone(monkeypatch):
    monkeypatch.setattr(legacy, "LEGACY_KEYS", {"simulate": {"wl_max": "bit_speed_max"}, "*": {"old": "new"}})
    old = {"steady": {"wl_max": 3.5, "kind": "wl_max"}, "runs": [{"wl_max": 1.0}, 2.0], "old": None}
    assert legacy.upgrade(old, "simulate") == {
        "steady": {"bit_speed_max": 3.5, "kind": "wl_max"},
        "runs": [{"bit_speed_max": 1.0}, 2.0],
        "new": None,
    }
    other = legacy.upgrade(old, "periodic")
    assert other["new"] is None and "old" not in other and other["steady"] == old["steady"]
    assert old["steady"] == {"wl_max": 3.5, "kind": "wl_max"}  # the input is not changed in place


def test_an_old_diagram_names_its_parameter_by_its_path():
    old = {"param": "u", "points": [{"type": "hopf", "u": 1.69}], "branches": [{"param": "k_nl"}]}
    assert legacy.upgrade(old, "bifurcation") == {
        "param": "drive.u",
        "points": [{"type": "hopf", "drive.u": 1.69}],
        "branches": [{"param": "k_nl"}],
    }
    # Elsewhere a key "u" is not the parameter: an equilibrium curve's voltages are its drive values, and the
    # model's own drive parameter, named by the model, is kept.
    old = {"u": 2.0, "curve": {"u": [0.0, 1.0], "wl": [0.0, 0.5]}, "hopf_points": [{"u": 0.2, "omega": 0.1}]}
    assert legacy.upgrade(old, "equilibria") == {
        "u": 2.0,
        "curve": {"drive_value": [0.0, 1.0], "bit_speed": [0.0, 0.5]},
        "hopf_points": [{"drive_value": 0.2, "omega": 0.1}],
    }


def test_a_saved_datasets_old_variables_take_their_new_names_unless_both_are_there():
    assert legacy.variable_names(["kind", "wl_max", "wl_min", "period"]) == {"wl_max": "bit_max", "wl_min": "bit_min"}
    # A file holding the new name already keeps what it holds.
    assert legacy.variable_names(["bit_max", "wl_max"]) == {}
    assert legacy.variable_names(["kind", "bit_max"]) == {}
