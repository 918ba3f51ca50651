"""A Nao V6 under LoLA: its messages, the bridge process and its shared memory, the endpoint."""
