"""The table of renamed result keys: an old result maps onto the new names at every depth, values untouched."""

from drillnes import legacy


def test_upgrade_renames_old_keys_at_every_depth_and_leaves_values_alone(monkeypatch):
    monkeypatch.setattr(legacy, "LEGACY_KEYS", {"wl_max": "bit_speed_max"})
    old = {"steady": {"wl_max": 3.5, "kind": "wl_max"}, "runs": [{"wl_max": 1.0}, 2.0], "wl_max": None}
    assert legacy.upgrade(old) == {
        "steady": {"bit_speed_max": 3.5, "kind": "wl_max"},
        "runs": [{"bit_speed_max": 1.0}, 2.0],
        "bit_speed_max": None,
    }
    assert old["steady"] == {"wl_max": 3.5, "kind": "wl_max"}  # the input is not changed in place
