"""Fixtures and settings shared by the tests under tests/."""
import pytest

from softac.lab import runs

# the shared helpers assert on the tests' behalf: rewritten as a test file's asserts are, a failure shows its values
pytest.register_assert_rewrite("chapter_helpers", "cli_helpers")


@pytest.fixture
def plan(tmp_path):
    """The book's run plan with its results in a temporary folder (empty until a test publishes made-up runs)."""
    return runs.load_plan(results_root=tmp_path / "results")
