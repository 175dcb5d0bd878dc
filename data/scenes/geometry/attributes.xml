<!-- Mesh attributes (mesh_attribute): a PLY grid with a colour per vertex (the diffuse
     reflectance, interpolated) and a weight per face (a blend of that diffuse and a rough
     metal, read as a scalar), and a PLY quad with 8-bit vertex colours (used as stored,
     0-255, so scaled) blended with a colour per face.
     Meshes from `cargo run -p kestrel-core --example geometry_assets`. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="128"/>
    <default name="resy" value="64"/>
    <default name="pixel_format" value="rgb"/>
    <integrator type="path">
        <integer name="max_depth" value="6"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 0.6, 5.5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <string name="pixel_format" value="$pixel_format"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="constant"><rgb name="radiance" value="0.3"/></emitter>
    <emitter type="point">
        <point name="position" x="0" y="3" z="4"/>
        <rgb name="intensity" value="30"/>
    </emitter>

    <shape type="ply">
        <string name="filename" value="colors.ply"/>
        <transform name="to_world"><rotate y="1" angle="20"/><translate x="-1.3"/></transform>
        <bsdf type="blendbsdf">
            <texture name="weight" type="mesh_attribute">
                <string name="name" value="face_w"/>
            </texture>
            <bsdf type="diffuse">
                <texture name="reflectance" type="mesh_attribute">
                    <string name="name" value="vertex_color"/>
                </texture>
            </bsdf>
            <bsdf type="roughconductor">
                <float name="alpha" value="0.25"/>
                <string name="material" value="Cu"/>
            </bsdf>
        </bsdf>
    </shape>

    <shape type="ply">
        <string name="filename" value="colors_uchar.ply"/>
        <transform name="to_world"><rotate y="1" angle="-20"/><translate x="1.3"/></transform>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.5"/>
            <bsdf type="diffuse">
                <texture name="reflectance" type="mesh_attribute">
                    <string name="name" value="vertex_color"/>
                    <float name="scale" value="0.0039"/>
                </texture>
            </bsdf>
            <bsdf type="diffuse">
                <texture name="reflectance" type="mesh_attribute">
                    <string name="name" value="face_tint_color"/>
                </texture>
            </bsdf>
        </bsdf>
    </shape>
</scene>
