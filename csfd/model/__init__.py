"""The plain data model: frozen, slotted, unit-suffixed values. No asyncio, no I/O."""
