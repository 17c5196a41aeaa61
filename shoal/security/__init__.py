"""Identity on the bus: per-process credentials and Zenoh access control (``shoal secure``).

:mod:`.identities` names who is on the bus, :mod:`.acl` says what each may do,
:mod:`.pki` makes the certificates of ``--mtls``, :mod:`.store` writes and reads the
credentials folder (configs, passwords, keys) that ``shoal run --secure`` uses, and
:mod:`.cli` is the command. docs/security.md has the threat model.
"""
