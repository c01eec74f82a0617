"""`mrec users` and `mrec tokens`: the accounts of a data directory, from its own machine.

The command line acts as the local system user (Actor.cli()) with every right on the data
directory it can open, as it could read the database anyway; so the first admin is made here
(`mrec users add NAME --admin`) and a forgotten password is reset here.
"""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from backend.cli_options import DataDir, open_application, settings_from

ROLE_HELP = "viewer (read, export), operator (upload, live, flash download, calibration) or admin (boards, members, tokens, deleting, audit)"


def _password(from_stdin: bool) -> str:
    if from_stdin:
        return sys.stdin.readline().rstrip("\n")
    return typer.prompt("password", hide_input=True, confirmation_prompt=True)


def _run(ctx: typer.Context, data_dir: Path | None, work):
    """Run `work(application, actor)` with the CLI's refusals (one-line error, exit code)."""
    from backend.exits import refusals
    from backend.permissions import Actor

    application = open_application(settings_from(data_dir), ctx)
    try:
        with refusals():
            return work(application, Actor.cli())
    finally:
        application.close()


def _fleet_id(application, actor, name: str) -> int:
    from backend.usecases import accounts

    return int(accounts.fleet_by_name(application, actor, name)["id"])


def register(app: typer.Typer) -> None:
    users = typer.Typer(no_args_is_help=True, help="User accounts: add, list, passwd, remove, grant, link.")
    tokens = typer.Typer(no_args_is_help=True, help="API tokens for scripts and ingest stations: create, list, revoke.")
    app.add_typer(users, name="users")
    app.add_typer(tokens, name="tokens")

    @users.command("add")
    def add(
        ctx: typer.Context,
        name: str = typer.Argument(..., help="The user's sign-in name."),
        admin: bool = typer.Option(
            False, "--admin", help="Make them an admin of the fleet (default fleet: 'default')."
        ),
        fleet: str = typer.Option("default", "--fleet", help="The fleet to add them to."),
        role: str | None = typer.Option(None, "--role", help=ROLE_HELP),
        no_password: bool = typer.Option(
            False, "--no-password", help="No password: they sign in by `mrec users link`."
        ),
        password_stdin: bool = typer.Option(False, "--password-stdin", help="Read the password from standard input."),
        data_dir: Path | None = DataDir,
    ) -> None:
        """Add a user (asks for the password twice). Exit 3 if the name is taken or the password too short."""
        from backend.usecases import accounts

        password = None if no_password else _password(password_stdin)

        def work(application, actor):
            user = accounts.add_user(application, actor, name, password)
            give = "admin" if admin else role
            if give:
                accounts.set_member(application, actor, _fleet_id(application, actor, fleet), name, give)
            return user

        _run(ctx, data_dir, work)
        typer.echo(f"user {name} added" + (f", {'admin' if admin else role} of fleet {fleet}" if admin or role else ""))

    @users.command("list")
    def list_(ctx: typer.Context, data_dir: Path | None = DataDir) -> None:
        """Every user with their fleets and roles."""
        from backend.usecases import accounts

        for user in _run(ctx, data_dir, accounts.list_users):
            fleets = ", ".join(f"{f['name']}:{f['role']}" for f in user["fleets"]) or "no fleet"
            password = "" if user["has_password"] else "  (no password)"
            typer.echo(f"{user['name']}\t{fleets}{password}")

    @users.command("passwd")
    def passwd(
        ctx: typer.Context,
        name: str = typer.Argument(...),
        password_stdin: bool = typer.Option(False, "--password-stdin", help="Read the password from standard input."),
        data_dir: Path | None = DataDir,
    ) -> None:
        """Set a user's password; their sessions end. Exit 4 for an unknown user."""
        from backend.usecases import accounts

        password = _password(password_stdin)
        _run(ctx, data_dir, lambda application, actor: accounts.set_password(application, actor, name, password))
        typer.echo(f"password of {name} changed; their sessions have ended")

    @users.command("remove")
    def remove(ctx: typer.Context, name: str = typer.Argument(...), data_dir: Path | None = DataDir) -> None:
        """Remove a user (their sessions end; what they uploaded stays). Exit 4 for an unknown user."""
        from backend.usecases import accounts

        _run(ctx, data_dir, lambda application, actor: accounts.remove_user(application, actor, name))
        typer.echo(f"user {name} removed")

    @users.command("grant")
    def grant(
        ctx: typer.Context,
        name: str = typer.Argument(...),
        role: str = typer.Option(..., "--role", help=ROLE_HELP + ", or none to take them out of the fleet"),
        fleet: str = typer.Option("default", "--fleet", help="The fleet (see `mrec users fleets`)."),
        data_dir: Path | None = DataDir,
    ) -> None:
        """Give a user a role in a fleet. Exit 4 for an unknown user or fleet, 3 for an unknown role."""
        from backend.usecases import accounts

        def work(application, actor):
            fleet_id = _fleet_id(application, actor, fleet)
            accounts.set_member(application, actor, fleet_id, name, None if role == "none" else role)

        _run(ctx, data_dir, work)
        typer.echo(f"{name}: {role} of fleet {fleet}" if role != "none" else f"{name} is no longer in fleet {fleet}")

    @users.command("fleets")
    def fleets(
        ctx: typer.Context,
        add: str | None = typer.Option(None, "--add", help="Make a fleet with this name first."),
        data_dir: Path | None = DataDir,
    ) -> None:
        """List the fleets (with --add NAME: create one first). Exit 3 if the name is taken."""
        from backend.usecases import accounts

        def work(application, actor):
            if add:
                accounts.create_fleet(application, actor, add)
            return accounts.list_fleets(application, actor)

        for f in _run(ctx, data_dir, work):
            typer.echo(f"{f['id']}\t{f['name']}\t{f['n_boards']} board(s)\t{f['n_members']} member(s)")

    @users.command("link")
    def link(
        ctx: typer.Context,
        name: str = typer.Argument(...),
        url: str = typer.Option("http://127.0.0.1:8000", "--url", help="The dashboard's address."),
        data_dir: Path | None = DataDir,
    ) -> None:
        """Print a one-time sign-in link for the user (valid 24 h; Jupyter's model)."""
        from backend.usecases import accounts

        secret = _run(ctx, data_dir, lambda application, actor: accounts.sign_in_link(application, actor, name))
        typer.echo(f"{url.rstrip('/')}/api/session/link/{secret}")

    @tokens.command()  # "create", from the function's name
    def create(
        ctx: typer.Context,
        name: str = typer.Argument(..., help="What it is for, e.g. the ingest station's name."),
        role: str = typer.Option("operator", "--role", help=ROLE_HELP),
        fleet: str = typer.Option("default", "--fleet"),
        data_dir: Path | None = DataDir,
    ) -> None:
        """Make an API token and print it, this once (`mrec ingest --server URL --token TOKEN`)."""
        from backend.usecases import accounts

        def work(application, actor):
            return accounts.create_token(application, actor, _fleet_id(application, actor, fleet), name, role)

        token, row = _run(ctx, data_dir, work)
        typer.echo(token)
        typer.echo(f"token {row['id']} ({name}): {role} of fleet {fleet}; it is shown only now", err=True)

    @tokens.command("list")
    def list_tokens(ctx: typer.Context, data_dir: Path | None = DataDir) -> None:
        """Every API token (never its secret): id, name, fleet, role, last use, revoked."""
        from backend.usecases import accounts

        for t in _run(ctx, data_dir, accounts.list_tokens):
            state = f"revoked {t['revoked_at']}" if t["revoked_at"] else f"last used {t['last_used_at'] or 'never'}"
            typer.echo(f"{t['id']}\t{t['name']}\t{t['fleet']}:{t['role']}\t{state}")

    @tokens.command("revoke")
    def revoke(
        ctx: typer.Context,
        token_id: int = typer.Argument(..., min=1, max=(1 << 63) - 1),
        data_dir: Path | None = DataDir,
    ) -> None:
        """Revoke a token: its next request is refused (401). Exit 4 for an unknown id."""
        from backend.usecases import accounts

        _run(ctx, data_dir, lambda application, actor: accounts.revoke_token(application, actor, token_id))
        typer.echo(f"token {token_id} revoked")
