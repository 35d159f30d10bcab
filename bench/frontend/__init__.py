"""The virtual front end: the stand as a LAN-XI module (Open API REST subset and binary stream), for ``bench serve``."""
