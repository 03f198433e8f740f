"""The add-on's panels in the 3D viewport sidebar (N panel, tab "mrgrid")."""

from __future__ import annotations

import bpy


class _Panel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "mrgrid"


class MRGRID_PT_project(_Panel, bpy.types.Panel):
    """The project and its inputs"""

    bl_label = "mrgrid: MR Grid Bake"

    def draw(self, context):
        s = context.scene.mrgrid
        col = self.layout.column(align=True)
        col.prop(s, "project_dir")
        row = col.row(align=True)
        row.prop(s, "reimport")
        row.prop(s, "save_blend")
        col.operator("mrgrid.setup_project", icon="FILE_NEW")
        col.separator()
        col.operator("mrgrid.import_real", icon="MESH_GRID")
        col.operator("mrgrid.import_virtual", icon="HOME")
        col.operator("mrgrid.import_poses", icon="OUTLINER_OB_CAMERA")
        col.operator("mrgrid.show_grid", icon="LIGHTPROBE_VOLUME" if bpy.app.version >= (4, 1) else "LIGHTPROBE_GRID")


class MRGRID_PT_lighting(_Panel, bpy.types.Panel):
    """The world light (real view at each point) and the artist's lights"""

    bl_label = "Lighting"
    bl_parent_id = "MRGRID_PT_project"

    def draw(self, context):
        s = context.scene.mrgrid
        col = self.layout.column(align=True)
        col.prop(s.bake, "sun_strength", text="Sun strength (empty = estimated)")
        col.prop(s.bake, "sun_colour", text="Sun colour (empty = estimated)")
        col.operator("mrgrid.setup_lighting", icon="LIGHT_SUN")
        world = context.scene.world
        nodes = world.node_tree.nodes if world is not None and world.node_tree is not None else {}
        if "mrgrid_background" in nodes:
            col.prop(nodes["mrgrid_background"].inputs["Strength"], "default_value", text="World strength")
        if "mrgrid_mapping" in nodes:
            col.prop(nodes["mrgrid_mapping"].inputs["Rotation"], "default_value", text="World rotation")
        lighting = bpy.data.collections.get("Lighting")
        if lighting is not None:
            col.label(text=f"Lighting: {len(lighting.all_objects)} object(s) (yours; never changed)")


class MRGRID_PT_bake(_Panel, bpy.types.Panel):
    """Bake options (the fields of operators.bake.BakeOptions) and the bake"""

    bl_label = "Bake"
    bl_parent_id = "MRGRID_PT_project"

    def draw(self, context):
        s = context.scene.mrgrid
        b = s.bake
        col = self.layout.column(align=True)
        for name in b.field_names:
            col.prop(b, name)
        col.separator()
        row = col.row(align=True)
        row.prop(s, "preview_point")
        row.prop(s, "preview_samples", text="spp")
        col.operator("mrgrid.preview_point", icon="RENDER_STILL")
        row = col.row(align=True)
        row.operator("mrgrid.check_bake", icon="VIEWZOOM")
        if s.bake_check:
            col.label(text=s.bake_check)
        col.operator("mrgrid.bake", icon="RENDER_ANIMATION")
        col.separator()
        col.operator("mrgrid.export", icon="EXPORT")


class MRGRID_PT_steps(_Panel, bpy.types.Panel):
    """Every other pipeline step: its options (the fields of its options dataclass) and a Run button"""

    bl_label = "Pipeline steps"
    bl_parent_id = "MRGRID_PT_project"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        from .props import STEP_GROUPS, step_group

        s = context.scene.mrgrid
        for name in STEP_GROUPS:
            header, body = self.layout.panel(f"mrgrid_step_{name}", default_closed=True)
            header.label(text=name)
            if body is None:
                continue
            group = step_group(s, name)
            col = body.column(align=True)
            for field in group.field_names:
                col.prop(group, field)
            row = col.row(align=True)
            row.operator("mrgrid.run_step", text=f"Run {name}", icon="PLAY").step = name
            row.operator("mrgrid.save_step_options", text="", icon="FILE_TICK").step = name


classes = (MRGRID_PT_project, MRGRID_PT_lighting, MRGRID_PT_bake, MRGRID_PT_steps)

register, unregister = bpy.utils.register_classes_factory(classes)
