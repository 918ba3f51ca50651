"""A Nao behind NAOqi's services (``qi``), with NAOqi 2.9's authenticated sessions."""
