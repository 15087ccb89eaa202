"""The bundled scene files, shipped as package data of `slrs.scenes` (see slrs.model.scene.SCENES_DIR)."""
