"""The `trustlab` command: serve the services, run the study, analyse recordings."""

from __future__ import annotations

import typer

from services.common.serve import DEFAULT_HOST, SERVICES

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__)


@app.callback()
def main() -> None:
    """TrustLab: robot trust from the cost of visual recall (ICDL 2021, reimplemented)."""


@app.command()
def serve(
    name: str = typer.Argument(..., help=f"one of: {', '.join(SERVICES)}"),
    host: str = typer.Option(DEFAULT_HOST, help="address to bind (loopback unless told otherwise)"),
    port: int = typer.Option(None, help="port (default: the service's own, see DESIGN)"),
    log_level: str = typer.Option("info"),
) -> None:
    """Run one service in the foreground."""
    from services.common.serve import serve as run

    if name not in SERVICES:
        raise typer.BadParameter(f"unknown service {name!r}; choose one of {', '.join(SERVICES)}")
    run(name, host=host, port=port, log_level=log_level)


if __name__ == "__main__":  # pragma: no cover
    app()
