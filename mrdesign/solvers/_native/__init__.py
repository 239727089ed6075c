"""The compiled kernels (C sources; built as the optional extension ``_lib``)."""
