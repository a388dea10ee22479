"""The KiloBot language: program model, node registry, compiler, interpreter, RPC client."""
