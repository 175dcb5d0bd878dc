<?xml version="1.0"?>
<!-- Instancing: one shapegroup (a smooth pyramid from a serialized file, a textured
     sphere and a cylinder, each with its own BSDF) placed five times, turned, scaled
     non-uniformly and mirrored; normals, uvs and BSDFs must follow each instance. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <integrator type="path"><integer name="max_depth" value="5"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 5, 10" target="0, 0.7, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="144"/>
            <integer name="height" value="96"/>
            <rfilter type="tent"/>
        </film>
    </sensor>

    <shape type="shapegroup" id="group">
        <shape type="serialized">
            <string name="filename" value="meshes_v4.serialized"/>
            <transform name="to_world"><rotate x="1" angle="-90"/><scale value="0.7"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.75, 0.35, 0.2"/></bsdf>
        </shape>
        <shape type="sphere">
            <point name="center" x="0.9" y="0.35" z="0.6"/>
            <float name="radius" value="0.35"/>
            <bsdf type="diffuse">
                <texture type="checkerboard" name="reflectance">
                    <transform name="to_uv"><scale x="8" y="4"/></transform>
                </texture>
            </bsdf>
        </shape>
        <shape type="cylinder">
            <point name="p0" x="-0.9" y="0" z="0.5"/>
            <point name="p1" x="-0.9" y="1.1" z="0.5"/>
            <float name="radius" value="0.2"/>
            <bsdf type="roughconductor"><string name="material" value="Cu"/><float name="alpha" value="0.15"/></bsdf>
        </shape>
    </shape>

    <shape type="instance"><ref id="group"/></shape>
    <shape type="instance">
        <ref id="group"/>
        <transform name="to_world"><rotate y="1" angle="60"/><translate x="-3.2" z="-1"/></transform>
    </shape>
    <shape type="instance">
        <ref id="group"/>
        <transform name="to_world"><scale x="1.4" y="0.6" z="1"/><rotate y="1" angle="-40"/><translate x="3.2" z="-1"/></transform>
    </shape>
    <shape type="instance">
        <ref id="group"/>
        <transform name="to_world"><scale x="-1" y="1" z="1"/><translate x="-2" z="2.5"/></transform>
    </shape>
    <shape type="instance">
        <ref id="group"/>
        <transform name="to_world"><rotate z="1" angle="25"/><scale value="0.5"/><translate x="2" y="0.3" z="2.5"/></transform>
    </shape>

    <shape type="rectangle">
        <transform name="to_world"><scale value="8"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="2" y="6" z="4"/>
        <float name="radius" value="0.8"/>
        <emitter type="area"><rgb name="radiance" value="12, 11, 10"/></emitter>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.25, 0.28, 0.35"/></emitter>
</scene>
