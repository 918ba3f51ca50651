"""The mesh-free Nao H25 V5 model: parameter table (:mod:`.params`) and URDF generator (:mod:`.urdf`)."""
