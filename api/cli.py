"""``yarnfit apikey create|list|revoke``: the keys that may write to the service.

``create`` prints the secret once, as its last line; only its sha256 is stored.
"""

from __future__ import annotations

import argparse

from core.errors import YarnfitError

__all__ = ["register"]


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "apikey", help="create, list or revoke the service's API keys",
        description="Manage the API keys sent as X-API-Key to the service's write endpoints "
                    "(the database of YARNFIT_HOME or DATABASE_URL).",
    )
    sub = parser.add_subparsers(dest="apikey_command", metavar="ACTION", required=True)
    create = sub.add_parser("create", help="create a key and print it once (last line)")
    create.add_argument("name", help="who or what the key is for")
    create.set_defaults(run=_create)
    listing = sub.add_parser("list", help="list keys (id, prefix, name, created, revoked)")
    listing.set_defaults(run=_list)
    revoke = sub.add_parser("revoke", help="revoke a key by its id or prefix")
    revoke.add_argument("key", help="id or prefix of the key")
    revoke.set_defaults(run=_revoke)


def _engine():
    from store.db import get_engine
    from store.migrate import upgrade
    from store.settings import get_settings

    url = get_settings().database_url
    upgrade(url)
    return get_engine(url)


def _create(args: argparse.Namespace) -> int:
    from api.keys import new_secret
    from store.db import session_scope
    from store.models import ApiKey

    name = args.name.strip()
    if not name or len(name) > 200:
        raise YarnfitError("the key name must be 1 to 200 characters")
    secret, prefix, digest = new_secret()
    with session_scope(_engine()) as session:
        key = ApiKey(name=name, key_hash=digest, prefix=prefix)
        session.add(key)
        session.flush()
        key_id = key.id
    print(f"created API key {key_id} ({name}); it is shown only now:")
    print(secret)
    return 0


def _list(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from store.db import session_scope
    from store.models import ApiKey

    with session_scope(_engine()) as session:
        keys = session.scalars(select(ApiKey).order_by(ApiKey.created_at)).all()
        for k in keys:
            revoked = k.revoked_at.isoformat(timespec="seconds") if k.revoked_at else "-"
            print(f"{k.id}  {k.prefix}  {k.created_at.isoformat(timespec='seconds')}  "
                  f"revoked={revoked}  {k.name}")
    return 0


def _revoke(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from store.db import session_scope
    from store.models import ApiKey, utcnow

    with session_scope(_engine()) as session:
        key = session.scalars(
            select(ApiKey).where((ApiKey.id == args.key) | (ApiKey.prefix == args.key))
        ).all()
        if len(key) != 1:
            raise YarnfitError(f"no single key has id or prefix {args.key!r} ({len(key)} match)")
        if key[0].revoked_at is None:
            key[0].revoked_at = utcnow()
        print(f"revoked API key {key[0].id} ({key[0].name})")
    return 0
