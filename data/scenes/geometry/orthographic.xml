<?xml version="1.0"?>
<!-- An orthographic camera (scaled and turned by to_world) with a lanczos filter,
     whose negative lobes ring at the edges of the bright objects. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <integrator type="path"><integer name="max_depth" value="4"/></integrator>
    <sensor type="orthographic">
        <float name="near_clip" value="0.5"/>
        <float name="far_clip" value="40"/>
        <transform name="to_world">
            <scale x="3.2" y="3.2" z="1"/>
            <lookat origin="4, 6, 8" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="96"/>
            <rfilter type="lanczos"><integer name="lobes" value="2"/></rfilter>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="6"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <transform name="to_uv"><scale x="6" y="6"/></transform>
            </texture>
        </bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale value="0.6"/><rotate y="1" angle="25"/><translate x="-1" y="0.6" z="0.3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.2"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.2" y="0.7" z="-0.4"/>
        <float name="radius" value="0.7"/>
        <bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.2"/></bsdf>
    </shape>
    <shape type="cylinder">
        <point name="p0" x="0.2" y="0" z="1.5"/>
        <point name="p1" x="0.2" y="1.4" z="1.5"/>
        <float name="radius" value="0.3"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.6, 0.3"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.5" y="2.2" z="-1.5"/>
        <float name="radius" value="0.25"/>
        <emitter type="area"><rgb name="radiance" value="40, 36, 30"/></emitter>
    </shape>
    <emitter type="point">
        <point name="position" x="2" y="4" z="3"/>
        <rgb name="intensity" value="20, 20, 20"/>
    </emitter>
    <emitter type="constant"><rgb name="radiance" value="0.2"/></emitter>
</scene>
