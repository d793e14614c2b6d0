"""Type stubs of ``facers._core``, the Rust extension. Use the wrappers in ``facers``: they coerce
and validate inputs; these functions expect exactly the dtypes and shapes stated."""

__version__: str
SUBPIXEL_BITS: int
