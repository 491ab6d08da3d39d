"""zenswarm's wire contract: message schemas, key expressions, codec and scenario schema.

Every process imports this package and nothing else of the others' to talk to them.
"""

from messages.header import SCHEMA_VERSION, Header, Stamper

__all__ = ["SCHEMA_VERSION", "Header", "Stamper"]
