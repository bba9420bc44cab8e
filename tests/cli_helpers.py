"""What the tests of softac's command line share: reading the one error line a user's mistake must print."""


def one_error_line(capsys) -> str:
    """The one `softac: error: ...` line on stderr, with no traceback beside it."""
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith("softac: error: ")]
    assert len(errors) == 1 and not any("Traceback" in line for line in err), err
    return errors[0]
