"""``python -m calibrate`` runs the command line, the same as the ``calibrate`` script."""

from calibrate_cli.cli import run

if __name__ == "__main__":
    run(prog_name="calibrate")
