"""A cached world built by an older builder, or from another spec, is known to be stale."""

from __future__ import annotations

from uasnav.world.builder import BUILDER_VERSION, stale_reason
from uasnav.world.folder import World


def test_current_world_is_not_stale_and_older_builders_are(tiny_world) -> None:
    assert tiny_world.manifest.builder_version == BUILDER_VERSION
    assert stale_reason(tiny_world) is None
    assert stale_reason(tiny_world, tiny_world.manifest.spec) is None
    older = World(tiny_world.root, tiny_world.manifest.replaced(builder_version=BUILDER_VERSION - 1))
    reason = stale_reason(older)
    assert reason is not None and f"version {BUILDER_VERSION - 1}" in reason


def test_a_world_built_from_another_spec_is_stale(tiny_world) -> None:
    other = tiny_world.manifest.spec.replaced(seed=tiny_world.manifest.spec.seed + 1)
    assert stale_reason(tiny_world, other) == "built from a different world spec"
