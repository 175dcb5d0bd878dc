<!-- A projector casting an image and a spot light casting a texture onto a floor, a
     wall and a sphere. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="128"/>
    <default name="resy" value="64"/>
    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="0, 2.5, 5" target="0, 0.3, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="0.08"/></emitter>
    <emitter type="projector">
        <transform name="to_world"><lookat origin="-1.5, 3, 2" target="-0.5, 0, 0" up="0, 1, 0"/></transform>
        <texture name="irradiance" type="bitmap">
            <string name="filename" value="../materials/ripples.png"/>
        </texture>
        <float name="scale" value="12"/>
        <float name="fov" value="35"/>
    </emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="2, 3, 1" target="1.2, 0, -0.5" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="60"/>
        <float name="cutoff_angle" value="25"/>
        <texture name="texture" type="bitmap">
            <string name="filename" value="../geometry/marker.png"/>
        </texture>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world"><scale value="5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="5"/><translate z="-2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.2" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="roughplastic"><float name="alpha" value="0.2"/><rgb name="diffuse_reflectance" value="0.8, 0.8, 0.8"/></bsdf>
    </shape>
</scene>
