<!-- Textured area lights: a panel whose radiance is an image (seen directly and lighting
     the floor and a sphere) and a sphere light with a checkerboard radiance; a disk
     with a directionalarea emitter facing the camera, which camera-side integrators do
     not see (black). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="128"/>
    <default name="resy" value="64"/>
    <integrator type="path">
        <integer name="max_depth" value="5"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 1.6, 5" target="0, 0.7, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="point"><point name="position" x="0" y="3" z="2"/><rgb name="intensity" value="6"/></emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="1.2" y="0.8"/><rotate y="1" angle="15"/><translate x="-0.8" y="1.2" z="-1"/></transform>
        <emitter type="area">
            <texture name="radiance" type="bitmap">
                <string name="filename" value="../geometry/marker.png"/>
                <string name="filter_type" value="nearest"/>
            </texture>
        </emitter>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.3" y="0.5" z="0.3"/>
        <float name="radius" value="0.5"/>
        <bsdf type="roughplastic"><float name="alpha" value="0.2"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.8" y="1.8" z="-0.6"/>
        <float name="radius" value="0.3"/>
        <emitter type="area">
            <texture name="radiance" type="checkerboard">
                <rgb name="color0" value="1, 0.75, 0.25"/>
                <rgb name="color1" value="0.06, 0.12, 0.5"/>
                <transform name="to_uv"><scale x="6" y="3"/></transform>
            </texture>
        </emitter>
    </shape>
    <shape type="disk">
        <transform name="to_world"><scale value="0.3"/><translate x="-1.6" y="0.4" z="0.5"/></transform>
        <emitter type="directionalarea"><rgb name="radiance" value="5"/></emitter>
    </shape>
</scene>
